"""Run cpsdesign from a checkout without installing: ``python cli.py synth designs/robotino.yaml``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "src"))

from cpsdesign.cli.app import main  # noqa: E402

if __name__ == "__main__":
    main()
