from sitl.cli import entry

entry()
