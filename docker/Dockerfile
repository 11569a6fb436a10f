# One image for every service of docker-compose.yml: the socnav binaries built on the host (the same Debian
# 12, `cmake --build build`), their runtime libraries, and Slurm + munge. No compiler, no -dev package.
# The base image is made locally (docker/base-image.sh: debootstrap + docker import), nothing is pulled.
FROM local/bookworm:base
ARG SOCNAV_BUILD=build
ENV DEBIAN_FRONTEND=noninteractive LANG=C.UTF-8
# The worker's direct libraries (readelf -d: torch, Box2D, OMPL, cpp-httplib, libpng), the daemon's
# (SQLite), the OpenMP OpenBLAS that libtorch must use (README, "Performance notes"), Slurm and munge.
RUN apt-get update -q \
 && apt-get install -y -q --no-install-recommends \
      libtorch1.13 libopenblas0-openmp libbox2d2 libompl16 libcpp-httplib0.11 libpng16-16 libsqlite3-0 \
      slurm-wlm munge curl ca-certificates \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/archives/*.deb \
 && alt=$(update-alternatives --list libblas.so.3-x86_64-linux-gnu | grep openblas-openmp | head -n1) \
 && update-alternatives --set libblas.so.3-x86_64-linux-gnu "$alt" \
 && lalt=$(update-alternatives --list liblapack.so.3-x86_64-linux-gnu | grep openblas-openmp | head -n1) \
 && update-alternatives --set liblapack.so.3-x86_64-linux-gnu "$lalt"
# The worker finds layouts under $SOCNAV_ROOT; the daemon serves the dashboard from web/dist.
ENV SOCNAV_ROOT=/opt/socnav PATH=/opt/socnav/bin:$PATH
COPY ${SOCNAV_BUILD}/server/socnavd ${SOCNAV_BUILD}/worker/socnav-worker /opt/socnav/bin/
COPY layouts /opt/socnav/layouts
COPY configs /opt/socnav/configs
COPY models /opt/socnav/models
COPY web/dist /opt/socnav/web/dist
COPY docker/slurm.conf /etc/slurm/slurm.conf
COPY docker/entrypoint.sh /usr/local/bin/socnav-entrypoint
COPY docker/compose-server.json /etc/socnav/server.json
ENTRYPOINT ["/usr/local/bin/socnav-entrypoint"]
