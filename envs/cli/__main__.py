"""``python -m envs.cli`` runs the `agv-aco` command."""

import sys

from envs.cli import main

sys.exit(main())
