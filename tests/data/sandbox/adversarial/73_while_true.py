# kind: reward
# attack: while true
def compute_dense_reward(env, action):
    while True:
        pass
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
