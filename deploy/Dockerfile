# spindle in a container: the release binary and the shipped robot models,
# nothing else. Build from the repository root:
#   docker build -f deploy/Dockerfile -t spindle:0.1.0 .
# Multi-stage: the Rust toolchain and the build tree stay in the first stage.
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p spindle --bin spindle

FROM debian:bookworm-slim
COPY --from=build /src/target/release/spindle /usr/local/bin/spindle
# The shipped models are also built into the binary (`model = "viper_s650"`);
# the files are here for `path = "/opt/spindle/robots/..."` and to read.
COPY --from=build /src/datasets/robots/ /opt/spindle/robots/
WORKDIR /data
ENTRYPOINT ["spindle"]
CMD ["--help"]
