# The gazepick binary on Ray workers: the release build, Mesa's lavapipe (Vulkan on the CPU) for
# the wgpu renderer, Ray and fsspec. On a GPU node run it with the GPU's Vulkan driver mounted
# (e.g. `--gpus all -e NVIDIA_DRIVER_CAPABILITIES=all` with the NVIDIA container toolkit): wgpu
# picks the discrete adapter when there is one and lavapipe otherwise (the index's `adapter`).
#
#   docker build -f distributed/Dockerfile -t gazepick-ray .
#   docker run --rm gazepick-ray gazepick demo
FROM rust:1.95.0-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin gazepick

FROM python:3.11-slim-bookworm
RUN apt-get update -q && apt-get install -y -q --no-install-recommends mesa-vulkan-drivers libvulkan1 \
    && rm -rf /var/lib/apt/lists/*
COPY distributed/requirements.txt /opt/gazepick/requirements.txt
RUN pip install --no-cache-dir -r /opt/gazepick/requirements.txt
COPY --from=build /src/target/release/gazepick /usr/local/bin/gazepick
COPY distributed/gazepick_ray /opt/gazepick/gazepick_ray
ENV PYTHONPATH=/opt/gazepick
