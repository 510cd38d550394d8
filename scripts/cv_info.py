#!/usr/bin/env python3
"""What a benchmark records about a Python peer's OpenCV, as one JSON line: the interpreter,
OpenCV's version, its parallel framework (Debian's build uses TBB, the pip wheel pthreads),
its default thread count, numpy's version and, for a pip install, the wheel's package version.

Usage: PYTHON scripts/cv_info.py   (run by the interpreter being described; an interpreter
inside the repository, the venv, is named relative to it)
"""
import json
import os
import sys

import cv2
import numpy

framework = next((line.split(":", 1)[1].strip() for line in cv2.getBuildInformation().splitlines()
                  if "Parallel framework" in line), "unknown")
try:
    from importlib import metadata

    wheel = metadata.version("opencv-contrib-python-headless")
except Exception:  # not a pip install (Debian's python3-opencv)
    wheel = None
root = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
python = sys.executable
if python.startswith(root + os.sep):  # the venv under target/: recorded relative to the repository
    python = os.path.relpath(python, root)
print(json.dumps({
    "python": python,
    "opencv": cv2.__version__,
    "parallel_framework": framework,
    "default_threads": cv2.getNumThreads(),
    "numpy": numpy.__version__,
    "wheel": wheel,
    "label": f"pip wheel opencv-contrib-python-headless {wheel}" if wheel else "python3-opencv (Debian)",
}))
