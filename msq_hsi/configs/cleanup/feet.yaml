# @package _global_
# Foot contact cleanup (msq.foot_cleanup.FootCleanupConfig): `cleanup=true` on msq generate |
# control | inpaint | edit, the `footclean` hook of hsi generate, and the motion-task table.
height: 0.05        # m; a foot joint this close to its support may be planted (= the skating metric's)
max_speed: 1.5      # m/s; faster (smoothed over smooth_s) is a swinging foot, not a contact
smooth_s: 0.15      # s
min_contact_s: 0.1  # s; shorter contacts are dropped
gap_s: 0.1          # s; shorter gaps between contacts are closed
blend_s: 0.15       # s; linear blend in and out of each pin
max_drift: 0.3      # m; a contact is split (re-planted) where the foot has slid this far
lock_root: false    # also shift the whole body to cancel planted feet's slide (moves the path)
sole_offset: 0.0    # m; the sole lies this far below the foot joints
lift: true          # a foot still moving while low after pinning is lifted clear (msq.foot_lift)
lift_speed: 0.5     # m/s; a low foot faster than this is lifted (the skating metric's threshold)
clearance: 0.01     # m; a lifted sole clears `height` by this much
lift_s: 0.1         # s; the lift rises and falls over this long
max_wait_drift: 0.45  # m; a re-plant waits for the other foot to stand, at most until this drift
replant_s: 0.1      # s; a re-plant steps from one pin to the next over about this long
