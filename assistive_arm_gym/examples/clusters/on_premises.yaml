# A Ray cluster of machines you have (on premises), started by Ray's cluster launcher from a checkout
# of this project (docs/clusters.md, "A cluster of your machines"):
#
#   ray up examples/clusters/on_premises.yaml            # installs and starts Ray on every machine
#   ray attach examples/clusters/on_premises.yaml        # a shell on the head; there:
#   cd ~/assistive_arm_gym && assistive-arm train --preset best --backend ray --ray-address auto --out runs/best
#   ray down examples/clusters/on_premises.yaml          # stops Ray on every machine
#
# Replace the addresses and the user; every machine needs SSH access with that key and Python 3.11.
cluster_name: assistive-arm
provider:
  type: local
  head_ip: 10.0.0.1
  worker_ips: [10.0.0.2, 10.0.0.3]
auth:
  ssh_user: YOUR_USER
  ssh_private_key: ~/.ssh/id_rsa
max_workers: 2  # the worker_ips: all of them from the start
upscaling_speed: 1.0
idle_timeout_minutes: 5
# This checkout, copied to the same place on every machine (ray up runs from the checkout's root).
file_mounts:
  ~/assistive_arm_gym: .
setup_commands:
  - python3 -m pip install torch==2.13.0 -e "$HOME/assistive_arm_gym[distributed]"
# RAY_worker_niceness=0: Ray runs its workers at nice 15 otherwise, behind any other busy process.
head_start_ray_commands:
  - ray stop
  - RAY_worker_niceness=0 ray start --head --port=6379 --autoscaling-config=~/ray_bootstrap_config.yaml
worker_start_ray_commands:
  - ray stop
  - RAY_worker_niceness=0 ray start --address=$RAY_HEAD_IP:6379
