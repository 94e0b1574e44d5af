# @title Set-up: run this cell first
# The same cell opens every notebook (tools/build_notebooks.py puts it there). It finds the course folder, the one
# that holds exercises/, and imports from it. On Google Colab it keeps the course in your Google Drive: it fetches
# it there the first time (your exercises/ then survive the Colab machine being wiped) and installs Pymunk, the one
# package Colab lacks. Notebook 00 explains both.
COURSE_URL = ""  # where the course is published, for Colab; `make release COURSE_URL=...` fills it in

import os
import pathlib
import subprocess
import sys

from IPython import get_ipython

get_ipython().run_line_magic("load_ext", "autoreload")
get_ipython().run_line_magic("autoreload", "2")  # an edit saved in exercises/ counts at once


def on_colab() -> bool:
    try:
        import google.colab  # noqa: F401
    except ImportError:
        return False
    return True


def find_course() -> pathlib.Path:
    """The first folder from here up that holds exercises/ and autograder/, else $DDPG_COURSE."""
    here = pathlib.Path.cwd().resolve()
    for folder in (here, *here.parents):
        if (folder / "exercises").is_dir() and (folder / "autograder").is_dir():
            return folder
    if os.environ.get("DDPG_COURSE"):
        return pathlib.Path(os.environ["DDPG_COURSE"]).expanduser()
    raise RuntimeError(f"no course folder (one holding exercises/ and autograder/) in {here} or above it: open this "
                       "notebook from the course's notebooks/ folder, or set DDPG_COURSE to the course's folder")


def fetch_course(course: pathlib.Path) -> None:
    """Unpack the course's zip from COURSE_URL into course/, which does not exist yet (your work is never replaced)."""
    import urllib.request
    import zipfile

    if not COURSE_URL:
        raise RuntimeError("this copy of the notebook does not say where the course is published (COURSE_URL is "
                           "empty): open the notebooks from the links your instructor gave you")
    print(f"fetching the course from {COURSE_URL} into {course} ...")
    partial = course.with_name(course.name + ".partial")  # renamed to course/ once complete
    partial.mkdir(parents=True, exist_ok=True)
    archive, _ = urllib.request.urlretrieve(COURSE_URL, partial / "course.zip")
    with zipfile.ZipFile(archive) as zf:
        names = [n for n in zf.namelist() if not n.endswith("/")]
        top = os.path.commonpath(names) if len(names) > 1 else ""  # the bundle's student/ (or a repository's name)
        for name in names:
            rel = pathlib.PurePosixPath(name).relative_to(top) if top else pathlib.PurePosixPath(name)
            if rel.is_absolute() or ".." in rel.parts:
                continue
            (partial / rel).parent.mkdir(parents=True, exist_ok=True)
            (partial / rel).write_bytes(zf.read(name))
    pathlib.Path(archive).unlink()
    partial.rename(course)


def install_what_colab_lacks(course: pathlib.Path) -> None:
    """pip install the course's pins of the packages it imports that are missing (Pymunk), leaving alone every
    package Colab has (its own torch, numpy, ...)."""
    import importlib.util

    imports = {"torch": "torch", "gymnasium": "gymnasium", "pymunk": "pymunk", "numpy": "numpy",
               "matplotlib": "matplotlib", "pillow": "PIL", "tqdm": "tqdm"}
    pins = [line.strip() for line in (course / "environment.txt").read_text().splitlines()]
    missing = [pin for pin in pins if pin.split("==")[0] in imports
               and importlib.util.find_spec(imports[pin.split("==")[0]]) is None]
    if missing:
        print("installing " + ", ".join(pin.split(";")[0] for pin in missing))
        subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", *missing], check=True)


if on_colab():
    from google.colab import drive

    drive.mount("/content/drive")  # Colab asks once for access to your Drive
    COURSE = pathlib.Path(os.environ.get("DDPG_COURSE", "/content/drive/MyDrive/ddpg-course"))
    if not (COURSE / "exercises").is_dir():
        fetch_course(COURSE)
    install_what_colab_lacks(COURSE)
else:
    COURSE = find_course()
if str(COURSE) not in sys.path:
    sys.path.insert(0, str(COURSE))
