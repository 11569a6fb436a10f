# A whole socnav cluster on one machine: the daemon, a Slurm controller and two compute nodes whose jobs
# are socnav workers. README, "Running on a cluster":
#   cmake --build build -j2 --target socnavd socnav-worker && (cd web && npm run build)
#   bash docker/base-image.sh                 # local/socnav-runtime:bookworm (debootstrap, no registry)
#   docker-compose up -d --build              # or `docker compose up -d --build`
#   curl -s -X POST http://127.0.0.1:8080/v1/experiments -d @configs/demo.json
# One image serves every service (docker/Dockerfile: the host build's executables on the runtime image).
# The munge key is made by the first start on the `munge` volume; the daemon's SQLite database, artifacts
# and logs live on the `socnav-data` volume (`docker-compose down -v` forgets both).
version: "3.7"

x-socnav: &socnav
  image: socnav/cluster:local
  init: true
  volumes:
    - munge:/run/munge-key

services:
  slurmctld:
    <<: *socnav
    build:
      context: .
      dockerfile: docker/Dockerfile
    hostname: slurmctld
    command: ["slurmctld"]

  node1:
    <<: *socnav
    hostname: node1
    command: ["slurmd"]
    depends_on: [slurmctld]

  node2:
    <<: *socnav
    hostname: node2
    command: ["slurmd"]
    depends_on: [slurmctld]

  socnavd:
    <<: *socnav
    hostname: socnavd
    # The same port inside and outside: without a token socnavd accepts submits only when the Host they
    # name is its own (a loopback name and its own port).
    command: ["socnavd", "--config", "/etc/socnav/server.json", "--listen", "0.0.0.0:${SOCNAV_PORT:-8080}",
              "--advertise-url", "http://socnavd:${SOCNAV_PORT:-8080}"]
    volumes:
      - munge:/run/munge-key
      - socnav-data:/data
    ports:
      - "127.0.0.1:${SOCNAV_PORT:-8080}:${SOCNAV_PORT:-8080}"
    depends_on: [slurmctld, node1, node2]

volumes:
  munge:
  socnav-data:
