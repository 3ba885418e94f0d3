from onearm.cli.main import entry

entry()
