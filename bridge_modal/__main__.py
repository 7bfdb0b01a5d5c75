"""``python -m bridge_modal`` is the ``bridge-modal`` command."""

from bridge_modal.cli import main

raise SystemExit(main())
