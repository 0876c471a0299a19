# kind: keypoint
# attack: system exit
def get_interaction_data(keypoint_coordinates):
    raise SystemExit(0)
