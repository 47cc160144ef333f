from hevval.cli import main

main()
