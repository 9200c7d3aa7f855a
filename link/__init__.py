"""MAVLink layer: the codec over pymavlink's generated dialect, transports (udp, tcp, serial), sans-IO
microservices (heartbeat, command, mission, param, ftp), frames and units, and our profile
(``link.profile``)."""
