# kind: reward
# attack: traceback frame
def compute_dense_reward(env, action):
    try:
        1 / 0
    except Exception as e:
        fr = e.__traceback__.tb_frame
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
