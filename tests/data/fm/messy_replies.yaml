# Corpus of messy model replies: kind json|yaml|code; either `expect` (the parsed value), `contains`
# (code: substrings that must be in the extracted code) or `error` (substring of the ValueError).
- kind: json
  text: "Sure! Here is the result:\n```json\n{\"best\": 1, \"reason\": \"closer\"}\n```\nHope it helps."
  expect: {best: 1, reason: closer}
- kind: json
  text: "The scores are {\"1\": {\"score\": 0.7, \"description\": \"ok\"}} as requested."
  expect: {"1": {score: 0.7, description: ok}}
- kind: json
  text: "{\"points\": [[10, 20], [30, 40],], \"confidence\": 0.9,}"
  expect: {points: [[10, 20], [30, 40]], confidence: 0.9}
- kind: json
  text: "{'yaw': 10.0, 'pitch': -5, 'tx': 0.01, 'reasoning': 'tilt'}"
  expect: {yaw: 10.0, pitch: -5, tx: 0.01, reasoning: tilt}
- kind: json
  text: "{'ok': true, 'value': null, 'flag': false}"
  expect: {ok: true, value: null, flag: false}
- kind: json
  text: "{\n  // the best one\n  \"best\": 2, /* inline */ \"n\": 3\n}"
  expect: {best: 2, n: 3}
- kind: json
  text: "Note: use {braces} wisely. Answer: {\"text\": \"a {b} c\", \"k\": [1, {\"x\": \"}\"}]}"
  expect: {text: "a {b} c", k: [1, {x: "}"}]}
- kind: json
  text: "First try {not json at all} then the real one {\"score\": 1}"
  expect: {score: 1}
- kind: json
  text: "```\n[1, 2, 3]\n```"
  expect: [1, 2, 3]
- kind: json
  text: "I cannot score these images."
  error: no JSON object
- kind: json
  text: "{\"score\": 0.5, \"description\": \"truncated"
  error: no JSON object
- kind: json
  text: "{\"a\": 1 \"b\": 2}"
  error: invalid JSON
- kind: code
  text: "Here is the function.\n```python\nimport numpy as np\n\ndef f(x):\n    return np.sum(x)\n```\nIt sums."
  contains: ["import numpy as np", "def f(x):"]
  not_contains: ["It sums", "Here is"]
- kind: code
  text: "Below is my answer:\n\ndef get_interaction_data(keypoint_coordinates):\n    return None\n\nThis returns None because the task is done."
  contains: ["def get_interaction_data(keypoint_coordinates):", "return None"]
  not_contains: ["Below is", "because"]
- kind: code
  text: "Helper:\n```python\ndef helper(a):\n    return a * 2\n```\nMain:\n```python\ndef main(a):\n    return helper(a)\n```"
  required: [main]
  contains: ["def helper(a):", "def main(a):"]
- kind: code
  text: "~~~py\ndef g():\n    return 1\n~~~"
  contains: ["def g():"]
  not_contains: ["~~~"]
- kind: code
  text: "```python\ndef cut(x):\n    y = x + 1\n    return y\n"
  contains: ["def cut(x):", "return y"]
- kind: code
  text: "Example of usage:\n```python\nresult = compute_dense_reward(env, action)\n```\nImplementation:\n```python\ndef compute_dense_reward(env, action):\n    return 0, {}\n```"
  required: [compute_dense_reward]
  contains: ["def compute_dense_reward(env, action):"]
  not_contains: ["result = compute_dense_reward"]
- kind: code
  text: "I am not able to write this code."
  error: no Python code
- kind: yaml
  text: "```yaml\nname: demo\nobjects:\n  - name: apple\n    scale: 1.0\n```"
  expect: {name: demo, objects: [{name: apple, scale: 1.0}]}
- kind: yaml
  text: "Here is the configuration you asked for:\nname: demo\nrobot:\n  name: leap\n\nLet me know if you need changes."
  expect: {name: demo, robot: {name: leap}}
- kind: yaml
  text: "stages:\n  - instruction: grasp the apple\n    method: RL\n    control_joint: hand\n"
  expect: {stages: [{instruction: grasp the apple, method: RL, control_joint: hand}]}
- kind: yaml
  text: "```yaml\nname: demo\n  objects: [1, 2\n```"
  error: invalid YAML
- kind: yaml
  text: "The scene looks fine, nothing to change."
  error: no YAML mapping
