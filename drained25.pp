/dev/fd/3: line 28: mps: command not found
