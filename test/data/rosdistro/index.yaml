# ros/rosdistro index-v4.yaml at commit 8468e88ccd523427f9131e39d2af0938f1c298b2 (2026-08-22), the jazzy entry only,
# without its distribution_cache URL (REP 153).
distributions:
  jazzy:
    distribution:
    - jazzy/distribution.yaml
    distribution_status: active
    distribution_type: ros2
    python_version: 3
type: index
version: 4
