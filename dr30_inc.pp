/dev/fd/3: line 45: mps: command not found
