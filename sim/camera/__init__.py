"""The camera simulator: :mod:`.bearing_camera` (pure bearing model, shared with the
tracker's measurement model) and :mod:`.node` (its Zenoh publisher inside ``homing sim``)."""
