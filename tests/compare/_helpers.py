import numpy as np


def center_error(result, problem) -> float:
    return float(np.linalg.norm(result.pose.center - problem.pose_true.center))


def rotation_error(result, problem) -> float:
    return result.pose.rotation_angle_to(problem.pose_true)
