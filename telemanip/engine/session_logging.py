"""Session logs of a live teleoperation session (the app's *Download session log*).

:func:`attach_session_recorder` adds a :class:`SessionRecorder` to a session's
simulation, with the master's unfiltered target as the master input; call it before
the session starts or through ``session.submit``. :func:`spooled_session_record` returns the
session so far with its event log as a :class:`SpooledRecord` (its rows left in the recorder's
spool: what the engine process hands the viewer, with the spool's file, whatever the session's
length), :func:`session_record` as a whole :class:`SessionRecord`, and :func:`session_log_bytes`
the MCAP file in memory, for ``client.send_file_download`` (no server paths). The laws switched during the session
show on ``/controller``; with a master link on, ``/master`` is what the master sent.
"""

from telemanip.engine.session import TeleopSession
from telemanip.loop.session_log import SessionRecord, SessionRecorder, SpooledRecord, session_mcap_bytes
from telemanip.sim.servo import ServoConfig


def attach_session_recorder(session: TeleopSession, rate_hz: float = 100.0) -> SessionRecorder:
    """Record ``session`` from now on at ``rate_hz`` [Hz]."""
    settings = session.plant_settings
    configuration = {
        "scenario": "teleoperation",
        "controller": session.controller_name,
        "uncertainty": settings.uncertainty,
        "seed": settings.seed,
        "disturbance": settings.disturbance,
        "disturbance_amplitude": list(settings.disturbance_amplitude),
        "friction": settings.friction,
        "sensor_noise": settings.sensor_noise,
        "dt": session.dt,
        "servo": ServoConfig(settings.servo).to_dict(),  # replay runs the loop the session ran
    }
    reference = session.teleop_reference
    return SessionRecorder(
        session.simulation, rate_hz=rate_hz, master=lambda _t: reference.target, configuration=configuration
    ).attach()


def spooled_session_record(session: TeleopSession, recorder: SessionRecorder) -> SpooledRecord:
    """The session so far, with its event log, its rows left in the spool (at most one block is copied)."""
    spooled = recorder.spooled()
    spooled.events = [(e.sim_time, e.severity, e.kind, e.message) for e in session.events]
    return spooled


def session_record(session: TeleopSession, recorder: SessionRecorder) -> SessionRecord:
    """The session so far, with its event log."""
    return spooled_session_record(session, recorder).read(recorder.spool.fileno())


def session_log_bytes(session: TeleopSession, recorder: SessionRecorder) -> bytes:
    """The session so far as an MCAP file in memory, with its event log."""
    return session_mcap_bytes(session_record(session, recorder), session.kinematics)
