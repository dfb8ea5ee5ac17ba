"""Configurations the tests of the robot as built share (not a test module)."""

# The TurtleBot3 in its lab loop (50 Hz, 20 ms late, EKF with motion capture, its DC motor) on its
# circle of 0.1 m (0.1 m/s, 1 rad/s), the paper's disturbance scaled by its wheel-space inertia.
TURTLEBOT_LAB = {
    "robot.model": "turtlebot3_burger",
    "robot.wheels": "wheel_right_joint,wheel_left_joint",
    "reference.speed": "0.1",
    "reference.turn_rate": "1",
    "disturbance.scaling": "inertia",
    "realism.level": "lab",
    "inner_laws": "gftsmc",
    "feasible.laws": "gftsmc",
}
