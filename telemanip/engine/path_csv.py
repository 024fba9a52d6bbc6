"""A master path held in memory (an upload, a pipe), read as ``telemanip run --path`` reads a file."""

from telemanip.errors import ConfigurationError
from telemanip.sim.trajectory import PathTrajectory

#: Largest path CSV the session parses [bytes]: 600 s at 50 rows/s of ``t,x,y,z`` is about 1.2 MB.
MAX_PATH_CSV_BYTES = 2_000_000


def parse_path_csv(content: str | bytes | None, source: str = "the path") -> PathTrajectory:
    """A path trajectory from CSV text or bytes held in memory, validated as ``telemanip run --path`` does.

    Args:
        content: the CSV ``t,x,y,z`` [s, m, trocar frame], at most :data:`MAX_PATH_CSV_BYTES`.
        source: how messages name it (e.g. the uploaded file's name, quoted).

    Raises:
        ConfigurationError: missing, too large, not UTF-8 text, or invalid; the message never
            repeats the content.
    """
    if content is None or len(content) == 0:
        raise ConfigurationError(f"{source} is empty: the path scenario needs a CSV of t,x,y,z [s, m]")
    if len(content) > MAX_PATH_CSV_BYTES:
        raise ConfigurationError(
            f"{source} is {len(content) / 1e6:.1f} MB; a path CSV may hold at most {MAX_PATH_CSV_BYTES / 1e6:.0f} MB"
        )
    if isinstance(content, bytes):
        try:
            content = content.decode("utf-8")
        except UnicodeDecodeError:
            raise ConfigurationError(f"{source} is not UTF-8 text: is it a CSV file of t,x,y,z?") from None
    if not isinstance(content, str) or "\x00" in content:
        raise ConfigurationError(f"{source} is not text: is it a CSV file of t,x,y,z?")
    return PathTrajectory.from_text(content, source)
