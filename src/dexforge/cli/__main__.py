from dexforge.cli import main

main()
