"""``telemanip replay``: a session log run again headless and compared with the log."""

import argparse
from pathlib import Path

from telemanip.cli.output import progress_printer

#: What ``telemanip replay --help`` says about the logs it takes and what its comparison means.
REPLAY_DESCRIPTION = """\
Run a session log again, headless, and compare the replay with the log at every logged instant
(joint angles [rad], tip [mm], trocar frame).

telemanip run --log FILE.mcap: replayed from the logged configuration (the circle) or the
  attached master path. A headless run is deterministic: tolerance 0, the replay must equal the
  log to the last bit.

The app's Download session log: replayed from the logged joint reference, the output of the live
  pipeline (link, virtual fixture, tremor filter and speed limit, limits, scope roll, holds,
  scenarios), every 10 ms, through the session's law, servo loop and plant; the logged law and
  gain changes, resets, scenario starts and adaptation resets are redone where the log puts them.
  Tolerance at each instant: the logged plus the replayed tip error there. The replay's reference
  is the session's at the logged instants, so the two arms, tracking the same desired tip, can
  differ by no more; between the instants it is a spline through them, and the encoder's counts
  and the friction make a path of their own out of that (0.07-0.14 mm of tip at most on
  generated sessions on the realistic loop, 0.004 mm on the ideal loop).
  Not reproduced, and named in the report: plant changes (the log holds the first plant only).
  Not in the log: events older than the app's last 500, and plant changes and adaptation resets
  in logs written before those were logged.
"""


def add_parser(commands) -> None:
    """Add ``telemanip replay`` to the subcommands."""
    replay = commands.add_parser(
        "replay",
        help="run a session log again headless and compare",
        description=REPLAY_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    replay.add_argument(
        "log",
        metavar="FILE.mcap",
        help="a session log: `telemanip run --log FILE.mcap`, or the app's Download session log",
    )
    replay.add_argument("--quiet", action="store_true", help="no progress lines")
    replay.set_defaults(handler=replay_command)


def replay_command(args: argparse.Namespace) -> int:
    """``telemanip replay``: run a session log again, headless, and print how the replay differs from it.

    A ``telemanip run --log`` log is replayed from its configuration (:mod:`telemanip.studies.replay`),
    an app session's from its logged joint reference (:mod:`telemanip.engine.session_replay`).
    """
    from telemanip.loop.session_log import REPLAY_TOPICS, check_session_log, read_session_log
    from telemanip.studies.replay import APP_SCENARIO, replay_run

    check_session_log(args.log)  # a bad file: its one-line refusal, and no "reading" line before it
    with progress_printer(args.quiet) as say:  # on a terminal the line is erased before the comparison
        if say is not None:  # decoding takes a second or more per minute of session
            say(f"replay: reading {args.log} ({Path(args.log).stat().st_size / 1e6:.1f} MB)")
        log = read_session_log(args.log, REPLAY_TOPICS)
        if log.configuration.get("scenario") == APP_SCENARIO:
            from telemanip.engine.session_replay import replay_session

            run = replay_session(log, progress=say)
        else:
            run = replay_run(log, progress=say)
    print(run.comparison().format())
    return 0
