"""Path constants for the paper's mobile manipulator description (data, no code paths)."""

from pathlib import Path

PACKAGE_PATH: Path = Path(__file__).resolve().parent
URDF_PATH: Path = PACKAGE_PATH / "urdf" / "mobile_manipulator.urdf"

__all__ = ["PACKAGE_PATH", "URDF_PATH"]
