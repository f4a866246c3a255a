"""size_motors: the drives of each joint over a duty cycle against their data sheets (issue 21)."""
import sys


def main(argv=None):
    """Entry point (placeholder until the tool lands): exit 2 with one line."""
    print('size_motors: not built yet', file=sys.stderr)
    return 2
