"""Teleoperation: the surgeon's master, the safety supervisor and the live session behind the app.

The master mapping (scale, clutch, limits), the tremor filter and speed limit, the live
joint reference through the trocar, the safety supervisor and its event log, the
real-time runner, the session (law switching, recorder) and the engine process that runs
it away from the viewer's GIL; the patient's stages (virtual fixture, scope roll, master
link), the camera-navigation task and the live session's MCAP log. Uses the loop; no viser import.
"""

from telemanip.teleop.access import AccessToken, is_loopback
from telemanip.teleop.camera_metrics import CameraFollowMetrics, CameraFollowScore
from telemanip.teleop.camera_modes import CAMERA_MODES, SURGEON_OVERRIDE_S
from telemanip.teleop.engine_process import EngineSettings, EngineUnavailableError, RemoteSession
from telemanip.teleop.fixture import DEFAULT_MARGIN, FixtureResult, VirtualFixture
from telemanip.teleop.live_reference import TeleopReference
from telemanip.teleop.master import MasterLimits, MasterMapping
from telemanip.teleop.patient import Patient, attach_patient, default_patient, score_path
from telemanip.teleop.patient_session import PatientSession
from telemanip.teleop.realtime import LoopStats, RealTimeRunner
from telemanip.teleop.safety import SEVERITIES, SafetyEvent, SafetyLimits, SafetySupervisor
from telemanip.teleop.scope_aim import Aim, aim_at, pick_tissue
from telemanip.teleop.session import (
    FEEDBACK_GAINS,
    HISTORY_RATE_HZ,
    HISTORY_SECONDS,
    MAX_PATH_CSV_BYTES,
    SCENARIOS,
    PlantSettings,
    SessionState,
    TeleopSession,
    parse_path_csv,
)
from telemanip.teleop.session_logging import attach_session_recorder, session_log_bytes
from telemanip.teleop.task import CameraNavigationTask, TaskCriteria, TaskScore, TaskTarget, place_targets
from telemanip.teleop.tip_filter import TipFilter

__all__ = [
    "AccessToken",
    "CAMERA_MODES",
    "CameraFollowMetrics",
    "CameraFollowScore",
    "SURGEON_OVERRIDE_S",
    "is_loopback",
    "Aim",
    "aim_at",
    "pick_tissue",
    "DEFAULT_MARGIN",
    "FEEDBACK_GAINS",
    "HISTORY_RATE_HZ",
    "HISTORY_SECONDS",
    "MAX_PATH_CSV_BYTES",
    "SCENARIOS",
    "SEVERITIES",
    "EngineSettings",
    "EngineUnavailableError",
    "CameraNavigationTask",
    "FixtureResult",
    "LoopStats",
    "MasterLimits",
    "MasterMapping",
    "Patient",
    "PatientSession",
    "PlantSettings",
    "RealTimeRunner",
    "RemoteSession",
    "SafetyEvent",
    "SafetyLimits",
    "SafetySupervisor",
    "SessionState",
    "TaskCriteria",
    "TaskScore",
    "TaskTarget",
    "TeleopReference",
    "TeleopSession",
    "TipFilter",
    "parse_path_csv",
    "VirtualFixture",
    "attach_patient",
    "attach_session_recorder",
    "default_patient",
    "place_targets",
    "score_path",
    "session_log_bytes",
]
