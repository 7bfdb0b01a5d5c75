"""Files and workflows built on the monitor and the twin — the floor above them.

``bridge_modal.io`` holds what the layers below import (validators, scenario files, the MCAP
reader and writer, the identified-modes format, the window history); what is here reads or
writes the objects of the layers above it:

* :mod:`~bridge_modal.workflows.node_config` — a node's YAML config → monitor or identifier
  settings (the files ``ros2 run`` gets as ``--params-file``);
* :mod:`~bridge_modal.workflows.baseline_file` — a healthy baseline kept as JSON, written
  atomically, never over a file it did not write;
* :mod:`~bridge_modal.workflows.twin_bag` — a twin run as an MCAP recording of the topics a
  monitoring stack sees;
* :mod:`~bridge_modal.workflows.windows_table` — judged windows from CSVs, window histories or
  replayed bags, for the baseline fit and check.
"""
