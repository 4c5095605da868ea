//! Compiles `uavsim/v1/uavsim.proto` and `grpc/health/v1/health.proto` with
//! protox (pure Rust, no system protoc) and generates the prost messages and
//! tonic clients and servers.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let proto = "uavsim/v1/uavsim.proto";
    println!("cargo:rerun-if-changed={proto}");
    let fds = protox::compile([proto], ["."])?;
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR")?);
    // The descriptor set feeds gRPC reflection.
    std::fs::write(
        out.join("uavsim_descriptor.bin"),
        prost::Message::encode_to_vec(&fds),
    )?;
    tonic_prost_build::configure()
        .bytes(".uavsim.v1")
        // Undecodable requests are INVALID_ARGUMENT, not prost's INTERNAL.
        .codec_path("crate::codec::UavsimCodec")
        .build_client(true)
        .build_server(true)
        .compile_fds(fds)?;

    // gRPC's health service, with List: prost's default codec.
    let health = "grpc/health/v1/health.proto";
    println!("cargo:rerun-if-changed={health}");
    let fds = protox::compile([health], ["."])?;
    std::fs::write(
        out.join("health_descriptor.bin"),
        prost::Message::encode_to_vec(&fds),
    )?;
    tonic_prost_build::configure()
        .build_client(true)
        .build_server(true)
        .compile_fds(fds)?;
    Ok(())
}
