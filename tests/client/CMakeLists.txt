# client tests (owned by the client work)
