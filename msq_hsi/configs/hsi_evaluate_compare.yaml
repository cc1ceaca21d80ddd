# hsi evaluate compare: two tables side by side (hsi.evaluate.cmd.CompareConfig)
a: ???                    # an hsi evaluate folder
b: ???                    # another
out: null                 # also write the comparison to this .md
