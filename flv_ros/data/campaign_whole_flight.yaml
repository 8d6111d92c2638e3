# The whole-flight joint-box campaign (issue 14 item 3; docs/robustness.md, "Whole-flight
# campaign").  Run: flv-ros montecarlo --campaign flv_ros/data/campaign_whole_flight.yaml
#   --workers 2 --out DIR   (add --modes / -n to fly other designs or fewer runs)
designs: [proposed, classical]  # classical: the baseline meeting most requirements (analyze)
runs: 3000
seed: 1
window: whole                   # 0-150 s, the vehicle table's flight
dispersions: joint-box          # the Monte Carlo's draws plus servo, delay, M_alpha, buffet
task_size: 250                  # 250 runs x 3 designs x 75 000 ticks: ~2 GB per task
target_failure: 0.001
