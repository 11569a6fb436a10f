# One image for every service of docker-compose.yml: the socnav executables built on the host (the same
# Debian 12, `cmake --build build`) on top of local/socnav-runtime:bookworm, which docker/base-image.sh makes
# with debootstrap: their runtime libraries, the OpenMP OpenBLAS, Slurm and munge. Nothing is pulled, nothing
# is compiled and no package is installed here: the build only copies files.
FROM local/socnav-runtime:bookworm
# An imported root file system has no environment of its own.
ENV LANG=C.UTF-8 SOCNAV_ROOT=/opt/socnav \
    PATH=/opt/socnav/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
ARG SOCNAV_BUILD=build
# The worker finds layouts under $SOCNAV_ROOT; the daemon serves the dashboard from web/dist.
COPY ${SOCNAV_BUILD}/server/socnavd ${SOCNAV_BUILD}/worker/socnav-worker /opt/socnav/bin/
COPY layouts /opt/socnav/layouts
COPY configs /opt/socnav/configs
COPY models /opt/socnav/models
COPY web/dist /opt/socnav/web/dist
COPY docker/slurm.conf /etc/slurm/slurm.conf
COPY docker/entrypoint.sh /usr/local/bin/socnav-entrypoint
COPY docker/compose-server.json /etc/socnav/server.json
ENTRYPOINT ["/usr/local/bin/socnav-entrypoint"]
