# Floor occupancy and path planning (scenes.navigation.NavigationConfig; hydra group `navigation`).
resolution: 0.05      # grid cell size, m
z_band: [0.1, 1.7]    # body-height band above the floor, m: geometry in it blocks a cell
margin: 0.2           # body radius, m: free cells are at least this far from geometry
stand_distance: 0.6   # standing approach: distance from the target's OBB edge, m
sit_distance: 0.35    # sitting approach: distance in front of the seat's front edge, m
path_spacing: 0.1     # planned paths are resampled at this arc-length step, m
