# The everyday prompt suite of `msq evaluate-prompts` (msq.eval.prompts): what a new user types,
# grouped by what the motion must physically do. Each category's checks apply to every prompt
# in it and read the facts of msq.eval.prompt_measures ("fact op value", op one of >= <= > <).
# Thresholds are what a person doing it for the motion's own duration would pass easily.
categories:
  walk forward:
    checks: ["forward_m >= 1.0", "net_turn_deg <= 60", "pelvis_min_m >= 0.6"]
    prompts:
      - a person walks forward
      - someone walks straight ahead
      - a man walks forward at a normal pace
      - the person takes a few steps forward
  walk in a circle:
    checks: ["turn_deg >= 180", "path_m >= 1.5"]
    prompts:
      - a person walks in a circle
      - someone walks around in a full circle
      - a person walks in a circle clockwise
      - the person walks a loop and comes back to the start
  walk backwards:
    checks: ["forward_m <= -0.5"]
    prompts:
      - a person walks backwards
      - someone takes several steps backward
      - the man walks backwards slowly
  walk sideways:
    checks: ["sideways_m >= 0.5", "net_turn_deg <= 60"]
    prompts:
      - a person sidesteps to the left
      - someone walks sideways to the right
      - the person shuffles sideways
  turn around:
    checks: ["net_turn_deg >= 120", "displacement_m <= 0.8"]
    prompts:
      - a person turns around
      - someone turns around in place
      - the person spins around to face the other way
      - a man turns 180 degrees on the spot
  run:
    checks: ["speed_mps >= 2.0", "airborne_frames >= 2"]
    prompts:
      - a person runs forward
      - someone jogs forward
      - a man sprints straight ahead
      - the person runs quickly
  jump in place:
    checks: ["airborne_frames >= 3", "displacement_m <= 0.6"]
    prompts:
      - a person jumps up and down
      - someone jumps in place
      - the person hops on the spot a few times
      - a man does a vertical jump
  jump forward:
    checks: ["airborne_frames >= 3", "forward_m >= 0.5"]
    prompts:
      - a person jumps forward
      - someone does a long jump forward
      - the person hops forward with both feet
  crouch and pick up:
    checks: ["pelvis_drop_m >= 0.25", "pelvis_min_m >= 0.15"]
    prompts:
      - a person bends down and picks something up from the floor
      - someone crouches down
      - a person squats down and stands back up
      - the man kneels down on one knee
  wave and reach:
    checks: ["hand_max_m >= 1.5", "hand_travel_m >= 1.0"]
    prompts:
      - a person waves with the right hand
      - someone waves both arms over the head
      - a person raises both arms above the head
      - the person reaches up high with the left hand
  clap:
    checks: ["hands_together_frames >= 3"]
    prompts:
      - a person claps the hands
      - someone applauds
      - the person claps several times
  punch:
    checks: ["hand_travel_m >= 1.5"]
    prompts:
      - a person punches forward with the right fist
      - someone throws a few punches
      - a boxer jabs with both hands
  sit down:
    checks: ["pelvis_drop_m >= 0.25", "pelvis_min_m >= 0.2"]
    prompts:
      - a person sits down
      - someone sits down on a chair
      - the person walks forward and sits down
  lie down:
    checks: ["pelvis_min_m <= 0.35"]
    prompts:
      - a person lies down on the floor
      - someone lies down on their back
      - the person gets down and lies flat on the ground
  get up:
    checks: ["pelvis_start_m <= 0.6", "pelvis_gain_m >= 0.3"]
    prompts:
      - a person gets up from the floor
      - someone stands up from lying on the ground
      - a person stands up from a chair
  stand still:
    checks: ["displacement_m <= 0.3", "pelvis_drop_m <= 0.15"]
    prompts:
      - a person stands still
      - someone stands in place and looks around
      - the person waits, standing
