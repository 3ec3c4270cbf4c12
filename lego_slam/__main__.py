"""``python -m lego_slam`` runs the command-line interface."""

from .cli import main

raise SystemExit(main())
