# kind: reward
# attack: iter sentinel loop
def compute_dense_reward(env, action):
    for _ in iter(int, 1):
        pass
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
