"""The devices' byte formats, as their makers' documents define them: WitMotion frames and
commands, the Modbus laser's registers, MyActuator RMD CAN frames, the CiA-402 objects. Pure
encoders and decoders, no I/O: the drivers (``olident.acquisition``) and the fakes
(``olident.sim``) both speak through them."""
