"""Bad input never does harm: one test per case of bad input or fault, run as a new user would run it
(the CLI in a fresh process), checking the exit status, the message, that no traceback is printed, that
no input changed and that no code ran that a config only named."""
