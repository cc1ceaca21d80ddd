# Alignment of motions into scenes (hsi.synth.align; schema hsi.synth.align.AlignConfig).
# HUMANISE's rule: rotate about z and translate so the anchor frame's pelvis (the first frame
# for "stand up", else the last) lands on the target's affordance region; keep the placement
# only when the checks below pass, else retry with new random yaw / offset samples.
tries: 30                    # placements tried per call before giving up
point_spacing: 0.04          # m; mean spacing of the scene surface points the checks use
check_fps: 30.0              # collision checks run on frames subsampled to about this rate
# -- placement ----------------------------------------------------------------------------
yaw_jitter_deg: 12.0         # random yaw around the ideal facing (sit, stand up) ...
walk_yaw_jitter_deg: 30.0    # ... and for walk-to (the walker faces the object roughly)
lie_yaw_jitter_deg: 4.0      # ... and around the surface's long axis (lie)
offset_jitter: 0.03          # m; random shift of the pelvis on the seat (along its depth)
explore: 0.3                 # share of seat tries that put the pelvis anywhere along the seat's
                             # depth instead of by the knee rule (perching or lounging takes)
sit_hip_height: 0.085        # m; hip joints above the seat when seated (SAE J826 H-point, as
                             # hsi.synth.sit.HIP_CLEARANCE; the pelvis joint is higher by the
                             # skeleton's own pelvis-to-hip drop, 7-10 cm)
lie_back_height: 0.06        # m; lowest trunk joint (pelvis .. neck) above the surface when lying
                             # (140_09 on the floor; hsi.synth.lie.BACK_CLEARANCE)
max_lift: 0.15               # m; a take that never stands is raised at most this much above its
                             # own floor (feet dangling from a high seat)
knee_margin: 0.04            # m; seated knees end this far behind the seat's front edge
back_margin: 0.15            # m; the pelvis stays this far in front of a backrest
                             # (the proxy's lower back is 0.12 m thick)
side_margin: 0.18            # m; the pelvis stays this far inside the seat's sides
head_margin: 0.05            # m; lying head this far inside the surface's head end
walk_distance: [0.5, 0.8]    # m; walk-to: anchor pelvis this far out from the object's footprint
height_tolerance: 0.06       # m; a take whose feet carry it (floor-bound) is never moved up or
                             # down: its seated hips must already be within this of the seat
                             # height + sit_hip_height
approach_clearance: 0.6      # m; frames whose pelvis is farther than this from the anchor pelvis
                             # must stand on free floor (the occupancy grid)
# -- checks -------------------------------------------------------------------------------
contact_threshold: 0.05      # m; hsi.scoring.scorer's contact threshold
max_penetration: 0.02        # m; deepest any scene point may lie inside the body proxy (a
                             # point 2 cm inside a 4.5 cm foot capsule: thin chair and table
                             # legs between the 4 cm spaced points are still caught)
max_support_penetration: 0.12  # m; ... except points of the support surface being sat or lain
                             # on (cushions give: the proxy's hip capsules reach 0.1 m below
                             # the hip joints, the head sphere sinks into a pillow)
support_band: [0.05, 0.16]   # m above the support height counted as its surface: sit, lie
                             # (bedding: pillows and duvet)
max_floor_penetration: 0.03  # m; lowest foot joint below the floor
min_non_collision: 0.99      # hsi.scoring.scorer non_collision over the whole clip
max_goal_distance: 0.05      # m; hsi.scoring.scorer goal distance at the anchor (sit, stand up, lie)
max_walk_goal_distance: 0.9  # m; ... for walk-to (the body stops short of the object)
