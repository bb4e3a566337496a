"""Screenshot of the rerun viewer showing a quadswarm run, on a machine without a display.

    pip install rerun-sdk==0.36.3        # the viewer, matching the SDK the crate links
    apt-get install mesa-vulkan-drivers  # lavapipe: Vulkan on the CPU
    python3 docs/rerun_screenshot.py target/release/quadswarm scenarios/paper_constraint.toml \
        docs/figures/rerun_viewer.png --duration-s 24

It starts `rerun --headless` on port 9877 (not the default 9876, so a viewer of yours is
left alone), streams the run to it with `quadswarm run --connect`, waits for the start-up
notifications to fade, asks the viewer for a screenshot and stops it. Arguments after the
output file go to `quadswarm run`.
"""
import os
import subprocess
import sys
import time

from rerun.experimental import ViewerClient

binary, scenario, out = sys.argv[1], sys.argv[2], sys.argv[3]
port = 9877
url = f"rerun+http://127.0.0.1:{port}/proxy"
env = dict(os.environ, VK_ICD_FILENAMES="/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
viewer = subprocess.Popen(
    ["rerun", "--headless", "--port", str(port), "--window-size", "1600x900", "--hide-welcome-screen"],
    env=env,
)
try:
    time.sleep(4)
    subprocess.run([binary, "run", scenario, "--quiet", *sys.argv[4:], "--connect", url], check=True)
    time.sleep(12)
    ViewerClient.connect(url).save_screenshot(out)
    time.sleep(2)
finally:
    viewer.terminate()
    viewer.wait(timeout=20)
    # `rerun` may be a launcher script; make sure the viewer itself is gone.
    subprocess.run(["pkill", "-f", f"headless --port {port}"], check=False)
