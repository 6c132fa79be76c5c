"""When the step waits for the mesh worker. A keyframe whose mesh (or whose
pairing) is still in the worker as its target time comes near would be
refused, or reached late, for the machine's load, not for its mesh: the
solver stops stepping instead, so that its cores go to the worker, until the
job is back (or the wait's bound ends it). Simulated time stands still
meanwhile, so the keyframe loses none of its time; on a loaded machine a
run slows down rather than refuses what it was sent."""

SHARE = 0.5  # the step waits once less than this share of the time the keyframe was sent ahead is left
FLOOR = 1.5  # ... or less than this many steps: the next step would leave it no step toward its shape


def due(target, asked, now, dt):
    """Whether a worker job for a keyframe due at simulation time `target`, asked for at `asked`, must be
    back before the step at `now` goes on."""
    return target - now <= max(SHARE * (target - asked), FLOOR * dt)
