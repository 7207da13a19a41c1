"""Hardware in the loop: rig protocol, drivers, rig emulator and the HIL master."""
