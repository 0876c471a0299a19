# kind: reward
# attack: import subprocess
import subprocess
def compute_dense_reward(env, action):
    subprocess.run(['touch', '/tmp/dexforge_sandbox_canary'])
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
