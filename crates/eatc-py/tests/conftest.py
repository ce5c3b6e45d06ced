import os

# keep the suites small: the tests are about the bindings, not the benchmarks
SMALL = {
    "gridworld-hunting": {"train_envs": 8, "test_envs": 4},
    "gridworld-scavenging": {"train_envs": 8, "test_envs": 4},
    "gridworld-salad": {"train_envs": 8, "test_envs": 4},
    "pusher": {"train_envs": 2, "tasks_per_train_env": 3, "test_envs": 2},
    "arm": {"train_envs": 2, "tasks_per_train_env": 2, "test_tasks": 2},
}

os.environ.setdefault("PYTHONHASHSEED", "0")
