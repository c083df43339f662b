"""Read a run's trace.csv (docs/formats.md, "Traces") and summarise it.

python examples/read_a_trace.py RUN_DIR/trace.csv
"""

import argparse

import numpy as np

from bodyimage.trace import read_trace, vector

parser = argparse.ArgumentParser()
parser.add_argument("trace")
args = parser.parse_args()

trace = read_trace(args.trace)  # {column: array}, NaN where a cell is empty
time = trace["time_s"]
muscles, tensions = vector(trace, "tension_N")  # names, (samples, muscles)
print(f"{len(time)} samples over {time[-1] - time[0]:.2f} s")
busiest = int(np.argmax(tensions.max(axis=0)))
print(f"highest tension: {tensions.max():.1f} N ({muscles[busiest]})")
joints, true = vector(trace, "joint_true_rad")
_, target = vector(trace, "joint_target_rad")
error = np.degrees(np.sqrt(np.mean((true - target) ** 2, axis=0)))
print(
    f"largest joint RMS error against θ*: {error.max():.2f} deg ({joints[int(np.argmax(error))]})"
)
if "wheel_angle_true_deg" in trace:  # a steering run
    lag = trace["wheel_angle_true_deg"] - trace["wheel_angle_target_deg"]
    print(f"wheel angle minus target: RMS {np.sqrt(np.mean(lag**2)):.2f} deg")
