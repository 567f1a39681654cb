"""Driving the joints along a plan while recording: the limits and the plan check, the schedule,
the MyActuator RMD and CiA-402 drives, and the device that commands them on the recording's clock."""
from olident.acquisition.joints.drive import JointsDrive, make_joints
from olident.acquisition.joints.plan import DriveSettings, JointLimit, MotorsLost, PlanRefused, check_plan
from olident.acquisition.joints.schedule import Schedule

__all__ = ["DriveSettings", "JointLimit", "MotorsLost", "PlanRefused", "check_plan", "Schedule", "JointsDrive",
           "make_joints"]
