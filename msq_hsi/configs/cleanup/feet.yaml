# @package _global_
# Foot contact cleanup (msq.foot_cleanup.FootCleanupConfig): `cleanup=true` on msq generate |
# control | inpaint | edit, the `footclean` hook of hsi generate, and the motion-task table.
height: 0.05        # m; a foot joint this close to its support may be planted (= the skating metric's)
max_speed: 1.5      # m/s; faster (smoothed over smooth_s) is a swinging foot, not a contact
smooth_s: 0.15      # s
min_contact_s: 0.1  # s; shorter contacts are dropped
gap_s: 0.1          # s; shorter gaps between contacts are closed
blend_s: 0.15       # s; linear blend in and out of each pin
max_drift: 0.2      # m; a contact is split (re-planted) where the foot has slid this far
lock_root: false    # also shift the whole body to cancel planted feet's slide (moves the path)
sole_offset: 0.0    # m; the sole lies this far below the foot joints
