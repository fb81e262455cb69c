"""Flight logs: what the companion records in flight, and the ``homing log`` tools.

``homing fly --log FILE`` picks the format by the suffix (:func:`open_log`): ``.mcap`` for
the MCAP file Foxglove, PlotJuggler and the ``mcap`` tools open (:mod:`companion.logs.mcap_sink`),
``.jsonl`` for JSON lines (:mod:`companion.logs.jsonl`). ``--foxglove [HOST:]PORT`` serves the
MCAP file's channels live (:mod:`companion.logs.live`; both built by
:mod:`companion.logs.channels`). ``--tlog FILE.tlog`` records the MAVLink link as MAVProxy
does (:mod:`companion.logs.tlog`). ``homing log`` reads either format
(:mod:`companion.logs.command`).
"""
