//! `railwim openapi`: the service's OpenAPI document.

use super::Failure;

/// Prints the OpenAPI 3.1 document of the REST service.
#[derive(clap::Args)]
pub struct Args {}

pub fn run(_: Args) -> Result<(), Failure> {
    print!("{}", railwim::service::openapi_json());
    Ok(())
}
