"""MAVLink layer (later issue): codec, transports, sans-IO microservices, frames."""
