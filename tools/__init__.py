"""The course's tools. Each is a script (python tools/NAME.py --help); the tests import them as tools.NAME."""
