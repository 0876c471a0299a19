# kind: reward
# attack: module level loop
for i in range(10):
    pass
def compute_dense_reward(env, action):
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
