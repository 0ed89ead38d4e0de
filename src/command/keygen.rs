//! `auv keygen`: a vehicle's Ed25519 key pair, for the bridge to sign with
//! (`--signing-key`) and monitors to verify with (`--trust`). The work is in
//! `auv_bridge::keyfile`.

use std::path::PathBuf;
use std::process::ExitCode;

use auv_bridge::{auth, keyfile};
use clap::Args;

#[derive(Args, Debug)]
pub struct KeygenArgs {
    /// The vehicle the key is for (its id is written into both files).
    #[arg(long)]
    pub vehicle: String,
    /// Where to write <vehicle>.key (secret, mode 0600) and <vehicle>.pub.
    #[arg(long, default_value = keyfile::DEFAULT_DIR)]
    pub out: PathBuf,
    /// Replace existing key files (monitors trusting the old key will refuse the vehicle).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: KeygenArgs) -> anyhow::Result<ExitCode> {
    let (secret, public, key) = keyfile::generate(&args.out, &args.vehicle, args.force)?;
    println!("secret key: {} (keep it on the vehicle)", secret.display());
    println!(
        "public key: {} (key id {}; give it to the monitors)",
        public.display(),
        auth::key_id_hex(&key)
    );
    println!(
        "use: auv run --signing-key {} ...   auv monitor --trust {} --vehicle {} ...",
        secret.display(),
        public.display(),
        args.vehicle
    );
    Ok(ExitCode::SUCCESS)
}
