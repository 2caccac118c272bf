# L2F on the official ROS 2 Jazzy image: the same pinned Python dependencies as ./l2f
# (requirements/python.txt + constraints.txt) and the workspace built with colcon.
#   docker build -f docker/Dockerfile -t l2f .
#   docker run --rm -it l2f ros2 run l2f_deconflict conflict_resolution_server --ros-args -r __ns:=/l2f
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends python3-pip python3-venv \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/l2f
COPY requirements/ requirements/

# A venv that also sees the apt-installed ROS 2 Python packages (rclpy, messages, colcon).
# torch: the CPU wheel of the pinned version, from the PyTorch CPU index.
RUN python3 -m venv --system-site-packages /opt/l2f/venv \
    && /opt/l2f/venv/bin/python -m pip install --no-cache-dir \
       --extra-index-url https://download.pytorch.org/whl/cpu \
       -r requirements/python.txt -c requirements/constraints.txt

ENV PATH=/opt/l2f/venv/bin:$PATH \
    ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET

COPY ros2_ws/src/ ros2_ws/src/
COPY tools/ tools/
COPY benchmarks/ benchmarks/
COPY l2f pyproject.toml README.md ./

# python -m colcon: entry points get the venv's interpreter, so ros2 run sees the pins.
WORKDIR /opt/l2f/ros2_ws
RUN . /opt/ros/jazzy/setup.bash \
    && python -m colcon build --symlink-install --event-handlers console_direct-
WORKDIR /opt/l2f

COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["bash"]
