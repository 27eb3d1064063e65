# isac in a container, for the Kubernetes Indexed Job of docs/cluster.md (or any cluster
# engine that runs images): a build stage with the Rust toolchain, then a slim image with only
# the binary and the shipped experiment files. From the repository root:
#   docker build -t your-registry/isac:latest .
#   docker run --rm your-registry/isac:latest reproduce fig3 --trials 1000 --out /tmp/r
# tools/docker-build-stage runs the build stage's commands without a Docker engine.
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p isac-cli \
 && ./target/release/isac --version

FROM debian:bookworm-slim
COPY --from=build /src/target/release/isac /usr/local/bin/isac
COPY configs /opt/isac/configs
WORKDIR /opt/isac
ENTRYPOINT ["isac"]
CMD ["--help"]
