"""``homing bench``: :mod:`.command` (bench files and the sub-command), :mod:`.table`,
:mod:`.merge`, :mod:`.batch` (episodes on all cores) and :mod:`.peers` (ALV and
Tron-Daniilidis laws for comparison)."""
