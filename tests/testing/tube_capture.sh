# Sourced by the script tests: a small tube test model and captures rendered from it, fast enough to
# fit in a second or two.
#   tube_model SCAPE DIR              DIR/tube.scape (30 rings × 20 segments, 3 parts, 3 betas)
#   tube_capture SCAPE DIR OUT N      DIR/OUT: N frames of random motion of DIR/tube.scape at
#                                     80×60, synth's camera ring 1 m high aimed at 0.5 m, 50° wide

tube_model() {
  "$1" tube-model --out "$2/tube.scape" --rings 30 --segments 20 --parts 3 --betas 3 > /dev/null
}

tube_capture() {
  "$1" synth --model "$2/tube.scape" --motion random --frames "$4" --width 80 --height 60 \
    --camera-height 1.0 --target-height 0.5 --fov 50 --out "$2/$3" > /dev/null
}
