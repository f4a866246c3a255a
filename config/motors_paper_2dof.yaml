# The drives of the paper's 2-DOF arm (config/paper_2dof.yaml) for size_motors:
#   size_motors RUN.mcap [more runs ...] --motors config/motors_paper_2dof.yaml
# One entry per joint of the recorded chain (a joint missing, or one the runs do not have, is
# refused). Every figure is on the MOTOR side of the gear:
#   gear_ratio     N, motor turns per joint turn (> 0; rad/m for a prismatic joint)
#   efficiency     eta of the gear, 0 < eta <= 1 (the motor pays the losses when it drives,
#                  the load when it drives the motor back)
#   rotor_inertia  J, kg m^2 (optional, default 0); reflected to the joint it is N^2 J. The
#                  paper's model already carries its motor inertias (motor_inertias of
#                  paper_2dof.yaml: I_m1 = 1.8e-2, I_m2 = 4.7605e-2 kg m^2 at the joints, in the
#                  recorded ~/model_parameters), so none is given here: size_motors says that it
#                  counted the model's, once.
#   rated_torque   N m, continuous: compared with the RMS motor torque over the cycle
#   peak_torque    N m, intermittent: compared with the peak |motor torque|
#   max_speed      rad/s: compared with the peak |motor speed|
#   torque_speed   optional [[speed rad/s, torque N m], ...], speeds increasing: the motor's
#                  envelope (every operating point must be under it; none beyond its last speed)
# The paper gives no motor data: these are direct drives (N = 1, no gear losses) with round
# ratings, an example to copy, not a selection.
joint1: {gear_ratio: 1.0, efficiency: 1.0, rated_torque: 2.0, peak_torque: 5.0, max_speed: 10.0}
joint2: {gear_ratio: 1.0, efficiency: 1.0, rated_torque: 2.0, peak_torque: 5.0, max_speed: 10.0}
